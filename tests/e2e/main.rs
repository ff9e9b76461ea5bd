// end-to-end tests
mod hybas;
mod identify;
mod reproduce;
mod simulate;
mod tune;
