"""Our fast joint-frame posing equals ViserUrdf's own (yourdfpy) update, frame by frame."""

import numpy as np
import viser
from viser.extras import ViserUrdf

from robots.nao_joints import LOLA_JOINTS
from robots.nao_model import URDF_PATH, default_model
from server.console.urdf_pose import FastUrdfPose


def test_fast_pose_matches_viser_urdf_update_cfg():
    server = viser.ViserServer(port=0, verbose=False)
    try:
        urdf = ViserUrdf(server, URDF_PATH, root_node_name="/r")
        fast = FastUrdfPose(urdf)
        limits = default_model().limits
        names = urdf.get_actuated_joint_names()
        index = {n: i for i, n in enumerate(LOLA_JOINTS)}
        order = np.array([index[n] for n in names])
        rng = np.random.default_rng(3)
        for _ in range(5):
            q = rng.uniform(limits.lower, limits.upper)
            urdf.update_cfg(q[order])
            ref_q = np.array([f.wxyz for f in fast.frames])
            ref_p = np.array([f.position for f in fast.frames])
            wxyz, pos = fast.transforms(q)
            sign = np.sign(np.sum(wxyz * ref_q, axis=1))[:, None]       # q ≡ −q
            np.testing.assert_allclose(wxyz * sign, ref_q, atol=1e-6)
            np.testing.assert_allclose(pos, ref_p, atol=1e-9)
    finally:
        server.stop()


def test_update_sends_a_slow_turn_and_only_the_frames_that_moved():
    """A joint turning by less than the tolerance per call is still sent once it has turned
    more than the tolerance since it was last sent; the other frames are not re-sent."""
    server = viser.ViserServer(port=0, verbose=False)
    try:
        fast = FastUrdfPose(ViserUrdf(server, URDF_PATH, root_node_name="/r"))
        head = int(np.nonzero(fast.src == LOLA_JOINTS.index("HeadYaw"))[0][0])
        q = np.zeros(len(LOLA_JOINTS))
        fast.update(q, 1e-3)
        others = {k: tuple(fast.frames[k].wxyz) for k in range(len(fast.frames)) if k != head}
        for _ in range(10):                        # 10 × 0.4 mrad: each below the 1 mrad gate
            q[LOLA_JOINTS.index("HeadYaw")] += 4e-4
            fast.update(q, 1e-3)
        wxyz, _ = fast.transforms(q)
        assert np.abs(np.asarray(fast.frames[head].wxyz) - wxyz[head]).max() <= 0.5e-3
        sent = np.asarray(fast.frames[head].wxyz)
        assert np.abs(sent - fast.transforms(np.zeros_like(q))[0][head]).max() > 1e-3   # turned
        assert all(tuple(fast.frames[k].wxyz) == v for k, v in others.items())
    finally:
        server.stop()
