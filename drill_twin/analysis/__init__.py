"""Analysis of drill-string runs: metrics on float64 SI arrays (`metrics`) and figures (`plots`).

`plots` imports matplotlib and is not imported here; use ``from drill_twin.analysis import plots``.
"""
from drill_twin.analysis.errors import AnalysisError
from drill_twin.analysis.metrics import (analysis_window, dominant_frequency,
                                         mechanical_specific_energy, regime_fractions, severity,
                                         sliding_severity, spectrum, summarize,
                                         summarize_run)
from drill_twin.analysis.results import DominantFrequency, RegimeFractions, RunMetrics, Spectrum

__all__ = ['AnalysisError', 'Spectrum', 'DominantFrequency', 'RegimeFractions', 'RunMetrics',
           'analysis_window', 'spectrum', 'dominant_frequency', 'severity', 'sliding_severity',
           'regime_fractions', 'mechanical_specific_energy', 'summarize', 'summarize_run']
