"""Issue 13 diagnosis: position and attitude (yaw, pitch, roll) error of causal.tum against gt.tum every 15 s.

    python rp.py RUNS_ONLINE/<flight> FLIGHT_DIR/gt.tum ref-odom ours-ekf
"""
import sys, numpy as np
from scipy.spatial.transform import Rotation as R
gt = np.loadtxt(sys.argv[2]); 
for est in sys.argv[3:]:
    ca = np.loadtxt(f"{sys.argv[1]}/{est}/causal.tum")
    print(est)
    for t in np.arange(30, ca[-1, 0], 15):
        i = np.searchsorted(gt[:, 0], t - 1e-6); j = np.searchsorted(ca[:, 0], t - 1e-6)
        eg = R.from_quat(gt[i, 4:8]).as_euler("ZYX", degrees=True); ec = R.from_quat(ca[j, 4:8]).as_euler("ZYX", degrees=True)
        d = (ec - eg + 180) % 360 - 180
        print(f" t={t:5.0f} err={np.linalg.norm(ca[j,1:4]-gt[i,1:4]):6.1f} dxyz={np.round(ca[j,1:4]-gt[i,1:4],1)} d(yaw,pitch,roll)={np.round(d,1)} gt_ypr={np.round(eg,1)}")
