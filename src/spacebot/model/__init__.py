"""Robot description and the centroidal quantities of paper sections II-III."""
