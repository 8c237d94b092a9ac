"""The built-in estimators, one module each (registered by name in ``aeromap_fg.plugins.ESTIMATORS``).

* ``ekf`` (:mod:`.ekf`): the paper's delayed-state SE(3) EKF;
* ``fixed-lag`` (:mod:`.fixed_lag`): ``gtsam.IncrementalFixedLagSmoother`` / ``BatchFixedLagSmoother``;
* ``isam2`` (:mod:`.isam2`): ``gtsam.ISAM2`` over the whole flight;
* :mod:`.graph`: the key bookkeeping both smoothers share.
"""
