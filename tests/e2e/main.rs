// end-to-end tests
mod common;
mod excite_noise;
mod figures;
mod flags;
mod help;
mod hybas;
mod ident_data;
mod identify;
mod records;
mod reproduce;
mod simulate;
mod stability;
mod tune;
