"""The example files vestim ships (vehicles/, columns/, scenarios/): the repository's examples/ folder, installed as ``vestim.examples``; ``vestim examples DIR`` copies them out."""
