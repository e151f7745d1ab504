//! The moduli measurement of section 5.
