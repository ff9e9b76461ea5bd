// end-to-end tests
mod common;
mod hybas;
mod identify;
mod reproduce;
mod simulate;
mod tune;
