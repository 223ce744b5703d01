"""Measuring a real Death Star from video (the paper's Section 3), and synthetic videos to test it.

renderer    synthetic videos of a simulated trial, with the truth beside them
soundtrack  synthetic range audio: shots, echoes, rings, background noise
media       PyAV reading/writing of frames and audio
paint       the paint colours and the HSV ranges that segment them
tracker     per-frame blobs -> camera-motion-free centroids -> angles
geometry    pivot, L1, L2 in pixels from the video; the spec's angle conventions
outliers    automatic rejection of bad frames (left as gaps)
audio       shot onsets from the sound track
dataset_writer  the measured-data files (spec/measured-data.md)
"""
