"""yodo: "You Only Demonstrate Once" (RSS 2022) rebuilt in simulation."""

import warnings

# SAPIEN says this on import wherever the system has no libvulkan, and falls back to its own
# copy; the ray-cast camera needs neither. It was a line of noise in every job's log.
warnings.filterwarnings("ignore", message="Failed to find system libvulkan", category=UserWarning)
