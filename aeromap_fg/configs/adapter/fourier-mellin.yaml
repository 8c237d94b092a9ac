# Options of the fourier-mellin scale-yaw adapter (make_adapter("fourier-mellin", **this)).
px: 256                 # working resolution of the UAV square and the tile crop
n_angles: 360           # log-polar rows over 360 deg (1 deg per row before sub-pixel refinement)
spectrum: gray          # gray | gradient (spectra of gradient-magnitude images)
use_footprint: true     # crop the tile to the prior's expected footprint first
scale_range: [0.33, 3.0]  # crop-relative scales outside this are rejected
peaks: 3                # strongest log-polar peaks tried, each with its half-turn twin, scored by NCC
zooms: [1.0]            # centre-crop fractions of the tile crop tried ([1.0, 0.6] also tries a UAV seeing < 0.7x the prior footprint; worse across years)
