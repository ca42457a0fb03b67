"""NUNOCS Net: dataset, network, symmetric loss, training and 9D-pose inference (paper Sec. IV-A).

Policy side: never imports yodo.sim. Inference gets a segmented point cloud only.
"""
