//! PNI TCM2.
