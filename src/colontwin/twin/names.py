"""The twin's components and the links between their blocks, by name: one definition, read by the twin
(:mod:`colontwin.twin.specs`, the SSP package) and by the run plan (``colontwin.scenes.plan``, which picks the ones
a scene runs). Imports nothing."""

#: The twin's components, in the order Algorithm 1 steps them (Gauss-Seidel), and their short labels (timings).
SLAVES = ("ColonEP", "ColonMechanics", "ColonLumen")
LABELS = {"ColonEP": "ep", "ColonMechanics": "mechanics", "ColonLumen": "lumen"}

#: The block links (start component, block, end component, block): the EP's slow-wave potential to the wall, ...
U_S_LINK = ("ColonEP", "u_s", "ColonMechanics", "u_s")
#: ... the wall's displacement back to the EP (mechano-electric feedback), ...
DISPLACEMENT_LINK = ("ColonMechanics", "displacement", "ColonEP", "displacement")
#: ... the wall's inner radius at the lumen stations to the lumen, ...
R_PROFILE_LINK = ("ColonMechanics", "r_profile", "ColonLumen", "r_profile")
#: ... and the link that closes the two-way loop: the lumen's pressure at the stations back to the wall (kPa).
TWO_WAY_LINK = ("ColonLumen", "p_profile", "ColonMechanics", "p_lumen_profile")

#: The EP mesh preset that selects the axial EP (:mod:`colontwin.twin.axial`).
AXIAL = "axial"
#: The EP mesh preset that selects the axial EP with a 3-D window EP around the patch (:mod:`colontwin.twin.ep_window`).
WINDOW = "window"
