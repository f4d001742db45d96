"""graspforce's service layer: the one request -> answer code path (services), the library API (library), the Client,
the command line and, with the `server` extra, the FastAPI application (main)."""
