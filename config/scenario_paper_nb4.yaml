# The paper's two simulations with the twin's everyday nb = 4 blades (config/paper.yaml, d0 = 1 mm):
# `drill-twin paper --scenario config/scenario_paper_nb4.yaml --out out/paper_nb4`. The default
# scenario (scenario_paper.yaml) uses nb = 5, which reproduces the paper (NOTES.md).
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
    overrides: {model: M2, alpha: 1.0}
    reference_hz: 7.40          # the paper: "close to the sixth natural frequency (7.40Hz)"
    reference_text: sixth natural frequency
  - name: M2_alpha0.80
    overrides: {model: M2, alpha: 0.8}
  - name: M2_alpha0.40
    overrides: {model: M2, alpha: 0.4}
  - name: M1
    overrides: {model: M1}
    reference_hz: 0.45          # the paper: "matches the fundamental one (0.45Hz)"
    reference_text: fundamental

simulation1: [M2_alpha1.00, M2_alpha0.80, M2_alpha0.40, M1]   # Fig. 5 panels (a)-(d)
simulation2: [M2_alpha1.00, M1]    # Figs. 6-9, drawn in this order (M1, the smoother, on top)
