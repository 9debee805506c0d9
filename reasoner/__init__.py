"""Symbolic core: the action ontology, scenes as OWL individuals, and the affordance reasoner."""
