"""Names of the architecture choices, without importing torch (for the CLI's help)."""

BACKBONES = ("resnet18", "resnet34", "resnet50", "resnet101", "mobilenet_v2")
ATTENTIONS = ("none", "cbam", "eca-cbam")
DECODERS = ("conv", "gsconv")
ANGLE_ENCODINGS = ("theta", "sincos")
PRESETS = ("paper", "cornell", "smoke", "synthetic")
SPLITS = ("image", "object", "none")
#: Network input channels: RGB, depth, or RGB then depth.
CHANNELS = {"rgb": 3, "depth": 1, "rgbd": 4}
