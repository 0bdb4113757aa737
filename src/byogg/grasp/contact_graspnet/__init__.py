"""Contact-GraspNet (NVlabs) in PyTorch."""
