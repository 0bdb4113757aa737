"""Point-cloud stage: metric depth D0 -> cropped, sampled cloud in the F0 camera frame."""

from byogg.pointcloud.cloud import SAMPLING_MODES, CloudConfig, depth_to_cloud, hand_mask, sample_pixels

__all__ = ["CloudConfig", "depth_to_cloud", "hand_mask", "sample_pixels", "SAMPLING_MODES"]
