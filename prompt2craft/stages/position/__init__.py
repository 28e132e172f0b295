"""The position stage: placement of a plan in the world, collisions, connectivity, contacts."""
