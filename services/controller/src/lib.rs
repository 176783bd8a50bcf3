//! Controller (paper section 6).
