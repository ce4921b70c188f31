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
