// end-to-end tests
mod common;
mod excite_noise;
mod figures;
mod flags;
mod help;
mod hostile;
mod hybas;
mod ident_data;
mod identify;
mod lab;
mod records;
mod reproduce;
mod scan;
mod simulate;
mod stability;
mod step;
mod tune;
