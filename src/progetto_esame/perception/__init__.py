"""The QR marker detector: image stages, the module-grid fit, the detector the node runs."""
