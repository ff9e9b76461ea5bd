// end-to-end tests
mod common;
mod hybas;
mod identify;
mod records;
mod reproduce;
mod simulate;
mod tune;
