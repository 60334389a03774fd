"""The robot models (MJCF) shipped as package data of ``twr.models``; see README.md here."""
