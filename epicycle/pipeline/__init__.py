"""Signal processing: speed, order tracking, spectra, planetary TSA, condition indicators."""
