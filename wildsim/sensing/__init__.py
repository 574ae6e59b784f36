"""What a drone sees: line of sight through the scene (``line_of_sight``, with the compiled proofs of
``ray_proofs``), the detector that can miss an animal (``perception``) and the observation vector
(``observation``).
"""
