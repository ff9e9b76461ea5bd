// end-to-end tests
mod hybas;
