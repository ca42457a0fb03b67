"""Perception from camera images, joint states, calibration and known (receptacle/robot) models.

Never imports ``yodo.sim`` and never reads ``Frame.segmentation`` (ground truth).
"""
