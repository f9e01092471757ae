"""accretion.model = "none": no accretion and no feedback. No stage is built for it, so the
gas near the BH is neither heated nor removed and the BH's mass stays fixed; a scene with
it runs exactly as one without an [accretion] section."""

NAME = "none"
REFERENCE = ""
ACTIVE = False
