"""What is done with the labels: phrases standardised to frames, the 5-of-9 aggregation, agreement."""
