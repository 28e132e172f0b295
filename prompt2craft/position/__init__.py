"""Position-stage validators: collision, connectivity and declared contacts of a posed assembly."""
