"""The linear lumped-parameter model (LPM) of planetary sets and the back-to-back bench.

Config → SI parameters (:mod:`.params`, :mod:`.default_lpm`), mass/stiffness/mesh matrices in one
code path for every variant (:mod:`.assembly`), time-varying mesh stiffness and its plug-in
protocol (:mod:`.mesh`, :mod:`.stiffness_grid`), stiffness-drop defects (:mod:`.defects`,
:mod:`.physical_defects`), the built model and nominal motion (:mod:`.lpm_model`), the elastic
response (:mod:`.response`), free vibration (:mod:`.modal`), the simulated recording
(:mod:`.simulate`, ``epicycle.models.simulate``) and its channels (:mod:`.channels`);
calibration to measured modes (:mod:`.calibration`, with targets and pairing in
:mod:`.modal_targets`, the study's modal tables in :mod:`.study_modes` and the comment-keeping
TOML writer in :mod:`.toml_edit`).
"""
