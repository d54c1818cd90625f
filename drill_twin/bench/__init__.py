"""The benchmarks: simulate (`drill-twin bench`), drive, live, waves (convergence), sweep."""
