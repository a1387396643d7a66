//! lgsf-server (being written)
