// end-to-end tests
mod common;
mod flags;
mod hybas;
mod identify;
mod records;
mod reproduce;
mod simulate;
mod stability;
mod tune;
