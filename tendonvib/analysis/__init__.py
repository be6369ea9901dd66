"""Analysis: the paper's results from recordings, simulated or measured alike.

metrics.py (Eq. 1), integration.py (offline double integration), frf.py (H1, Eq. 2),
fit.py (CasADi fit of Eq. 3 and rational models), timefreq.py (spectrogram, ridge,
envelope), recordings.py (CSV, MAT, HDF5 readers), identify.py (the identify pipeline),
plots.py (matplotlib figures), linearize.py (FMU linearisation).
"""
