"""Modal analysis: geometry, sections, beam, BEM, added mass, wet modes, families."""
