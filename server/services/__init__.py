"""The service's work, as keyword-only functions on a connection; routes only wire them."""
