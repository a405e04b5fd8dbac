"""The experiments of the paper (Sec. 8), one module each."""
