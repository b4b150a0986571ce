//! `gesture-features`: speech audio in, the paper's feature sets out.
#![deny(missing_docs)]
