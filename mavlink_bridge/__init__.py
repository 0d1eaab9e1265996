"""Everything that speaks MAVLink (through one pymavlink wrapper)."""
