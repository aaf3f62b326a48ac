"""Package data of pincal: real measurement sets whose licences allow shipping them (see README.md here)."""
