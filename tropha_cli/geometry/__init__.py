"""Pure geometry: rigid transforms, the docking transform chain (paper Eq. 5), motion plans."""
