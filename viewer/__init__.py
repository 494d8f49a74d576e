"""gi-view: a minimal moderngl viewer that samples what gi computed and computes no lighting.

Paper §5.2.4: an object is shaded by sampling the A_lm texture with its normal as the texture
coordinate and summing A_lm x L_lm, with L_lm as uniforms.
"""
