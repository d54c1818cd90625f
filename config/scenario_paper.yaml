# The paper's two simulations, reproduced by `drill-twin paper` (drill_twin/paper.py), with nb = 5
# blades (W0 = 172 kN as in config/paper.yaml, so d0 = 0.17 mm): the blade count that reproduces
# the paper (NOTES.md, "Which nb reproduces the paper"). M2 at alpha = 1 then sticks and slips near
# the sixth mode (the paper: 7.40 Hz) and alpha = 0.40 already behaves like M1, as in Fig. 5.
# The twin's everyday nb = 4 (d0 = 1 mm): config/scenario_paper_nb4.yaml.
#
# Simulation 1 (Fig. 5): M2 at alpha = 1.00, 0.80, 0.40 and M1. Simulation 2 (Figs. 6-9): M1
# against M2 at alpha = 1.00, the same two runs again (each run is simulated once).
# SI units. Every run starts from `config` and applies its `overrides` (keys of config/paper.yaml).

config: paper.yaml      # base parameter file, relative to this file
duration: 100.0         # simulated time of every run [s] (--duration overrides it)
start: paper            # initial state: paper ((17)-(19)) | nominal
sample_period: 1.0e-3   # output sampling of the simulation (metrics, figures) [s]
bag_rate: 100.0         # the bags hold every k-th sample, k = 1 / (bag_rate sample_period) [Hz]

runs:
  - name: M2_alpha1.00
    overrides: {model: M2, alpha: 1.0, nb: 5}
    reference_hz: 7.40          # the paper: "close to the sixth natural frequency (7.40Hz)"
    reference_text: sixth natural frequency
  - name: M2_alpha0.80
    overrides: {model: M2, alpha: 0.8, nb: 5}
  - name: M2_alpha0.40
    overrides: {model: M2, alpha: 0.4, nb: 5}
  - name: M1
    overrides: {model: M1, nb: 5}
    reference_hz: 0.45          # the paper: "matches the fundamental one (0.45Hz)"
    reference_text: fundamental

simulation1: [M2_alpha1.00, M2_alpha0.80, M2_alpha0.40, M1]   # Fig. 5 panels (a)-(d)
simulation2: [M2_alpha1.00, M1]    # Figs. 6-9, drawn in this order (M1, the smoother, on top)
