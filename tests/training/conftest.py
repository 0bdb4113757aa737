"""Training tests: load triton (if torch brought it) at collection, before any MuJoCo render.

MuJoCo's EGL context (Mesa llvmpipe) and triton both bundle LLVM; loading triton *after* an EGL
context exists segfaults the process, and torch imports triton lazily at the first optimizer step.
When the sim tests render in the same pytest process first, the training tests would crash.
"""

import contextlib

with contextlib.suppress(ImportError):
    import triton  # noqa: F401
