"""Pydantic v2 models of graspforce's HTTP contract, and the conversion between JSON and numpy."""
