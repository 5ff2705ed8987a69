# Written by hand from the ultralytics OBB dataset docs. Images (200x100 PNG) are made by the
# tests: images/train/a.png, images/val/b.png.
path: ../datasets/hand  # ultralytics resolves this against its own datasets folder; unused here
train: images/train
val: images/val
names:
  0: cup
  1: mug
