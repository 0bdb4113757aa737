"""byogg's nodes on zenoh: ``perception`` (depth and grasps for any registered components), ``control`` (the live
loop with perception through the ``remote`` components), ``view`` (the streams in rerun) and the launcher of
``byogg up`` (``docs/nodes.md``)."""
