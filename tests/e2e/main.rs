// end-to-end tests
mod hybas;
mod simulate;
mod tune;
