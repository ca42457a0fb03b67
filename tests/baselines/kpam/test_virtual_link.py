"""The object as a virtual link of the hand: with the keypoints right and no slip, the pose the
kPAM policy acts on follows the object from the table to the keypose above the shaft."""

import numpy as np

from yodo.baselines.keypoints import ordered
from yodo.baselines.kpam.configuration_kpam import KpamNetConfig, TrainKpamConfig
from yodo.baselines.kpam.detect import Detection, KeypointModel
from yodo.baselines.kpam.modeling_kpam import KeypointNet
from yodo.baselines.kpam.train import checkpoint_bytes
from yodo.trials.runner import Setting, TrialsConfig

NET = KpamNetConfig(widths=[4, 8, 8])


def test_the_carried_pose_follows_the_object_when_it_does_not_slip(assets_dir, tmp_path, monkeypatch):
    cfg = TrainKpamConfig(variant="kpam", kpam_net=NET, data_dir="-", out_dir="-")
    cfg.category.name = "gear"
    path = tmp_path / "baselines" / "kpam" / "gear" / "model.pt"
    path.parent.mkdir(parents=True)
    meta = dict(keypoints=["bore_bottom", "bore_top"], crop_size=32,
                config=dict(crop_margin=0.25, crop_min_side_px=24.0))
    path.write_bytes(checkpoint_bytes(KeypointNet(NET, 2, False), cfg, meta, {}))
    setting = Setting(TrialsConfig(method="kpam", task="gear_insertion", tolerance_mm=5.0,
                                   instance="gear3", trials=1, assets_dir=str(assets_dir),
                                   baselines_dir=str(tmp_path / "baselines"), out=str(tmp_path / "r.jsonl")))
    env = setting.env
    start = {}

    def true_keypoints(model, frame, mask):  # a perfect detector: the test is of what follows it
        with env._harness():
            pts, axes = ordered(env.episode.instance, env.object_pose)
            start["pose"] = env.object_pose
        return Detection(model.keypoints, pts, None, pts, np.zeros((2, 2)), np.zeros(3))

    monkeypatch.setattr(KeypointModel, "detect", true_keypoints)
    try:
        record = setting.trial(0)
        moved = np.linalg.norm(env.object_pose[:3, 3] - start["pose"][:3, 3])
    finally:
        env.close()
    assert record["failure_reason"] != "error", record["failure_detail"]
    assert np.max(record["start_keypoint_err_mm"]) < 1e-6
    assert moved > 0.05  # from the table to the shaft
    assert record["inhand_err_mm_keypose"] < 1.5  # the grip's settling, not the journey
    assert record["success"], record["failure_reason"]
