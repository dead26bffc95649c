"""One config dataclass per component, and the named profiles ``cpu`` and ``paper``."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields


@dataclass(frozen=True)
class EncoderConfig:
    """VGG-like CNN: 4 stages, stride 2 at the start of each, 3x3 conv + norm + ReLU."""
    channels: tuple = (16, 32, 64, 128)
    layers_per_stage: int = 2
    feature_dim: int = 64          # pooled multi-stage features are projected to this size
    norm: str = "group"            # "group" (GroupNorm, per image: same in train and eval), "batch", "none"
    pool_image: bool = True        # also pool the input image itself (full-resolution colour at the pixel)


@dataclass(frozen=True)
class DecoderConfig:
    """Per-view ResNet FC blocks, then deep-set layers with max pooling over views."""
    hidden: int = 128
    resnet_blocks: int = 3
    deepset_layers: int = 3
    point_frequencies: int = 6     # NeRF encoding: raw + sin/cos at 2^0..2^(F-1)
    camera_frequencies: int = 4
    view_frequencies: int = 6      # PE of the point in each camera's frame (0 = off)
    direction_frequencies: int = 4 # colour head: PE of the viewing direction
    # the views' exact masks as inputs (model.silhouette): per view the mask and signed boundary
    # distance at the point's projection, over the views the soft and the hard visual hull
    silhouette_input: bool = False
    # the point's world-frame PE and the camera code as decoder inputs; False: view-space inputs only
    # (the point in each view's frame, pixelNeRF), nothing a canonical world frame could teach
    world_inputs: bool = True


@dataclass(frozen=True)
class ModelConfig:
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    resolution: int = 128
    colour_head: bool = False      # 2D supervision (issue 6)


@dataclass(frozen=True)
class TrainConfig:
    batch_objects: int = 8
    points_per_object: int = 512
    surface_fraction: float = 0.3  # share of points drawn from cells next to the surface
    max_views: int = 5
    lr: float = 1e-3
    lr_decay_start: int = 0        # cosine decay of the learning rate from lr at this step ...
    lr_decay_end: int = 0          # ... to lr * lr_final at this one, constant after (end 0: no decay)
    lr_final: float = 0.05
    bce_weight: float = 1.0
    iou_weight: float = 0.1
    max_steps: int = 20000
    val_every: int = 500
    val_objects: int = 21
    val_points: int = 20000
    patience: int = 6              # validations without improvement before early stopping
    max_minutes: float = 75.0
    # 2D supervision (issue 6): rays through random pixels of a separate target view
    rays_per_object: int = 64
    ray_samples: int = 48
    mask_weight: float = 0.0       # optional BCE of the rendered silhouette to the exact mask (off: pure 2D)
    # each training object and its cameras turned together by a random rotation, so that no
    # orientation of the training shapes is a prior (the images, and so the labels, do not change)
    random_rotation: bool = False


PROFILES: dict[str, tuple[ModelConfig, TrainConfig]] = {
    "cpu": (ModelConfig(), TrainConfig()),
    "paper": (ModelConfig(EncoderConfig(channels=(32, 64, 128, 256), layers_per_stage=6, feature_dim=125),
                          DecoderConfig(hidden=250)),
              TrainConfig(batch_objects=16, points_per_object=1500, lr=1e-4, max_steps=300000,
                          val_every=2000, patience=10, max_minutes=48 * 60)),
    # for tests: trains in seconds
    "tiny": (ModelConfig(EncoderConfig(channels=(8, 16, 16, 32), layers_per_stage=1, feature_dim=32),
                         DecoderConfig(hidden=64, resnet_blocks=2, deepset_layers=2, point_frequencies=6,
                                       camera_frequencies=4, view_frequencies=4)),
             TrainConfig(batch_objects=1, points_per_object=2048, lr=2e-3, max_steps=300, val_every=100,
                         val_objects=1, val_points=5000, max_minutes=5)),
}


# --supervision 2d: the colour head is switched on and these TrainConfig fields replace the profile's
TRAIN_2D: dict[str, dict] = {
    "cpu": {"batch_objects": 4, "lr": 5e-4, "val_objects": 10, "val_points": 5000},
    "paper": {"rays_per_object": 32, "ray_samples": 128, "lr": 1e-4},
    "tiny": {"batch_objects": 1, "rays_per_object": 256, "ray_samples": 32, "lr": 2e-3},
}


def config_to_dict(cfg) -> dict:
    return asdict(cfg)


def model_config_from_dict(d: dict) -> ModelConfig:
    """Inverse of :func:`config_to_dict` for ModelConfig; unknown keys raise ValueError."""
    def build(cls, data):
        names = {f.name for f in fields(cls)}
        extra = set(data) - names
        if extra:
            raise ValueError(f"unknown {cls.__name__} fields {sorted(extra)}")
        kwargs = {}
        for f in fields(cls):
            if f.name not in data:
                continue
            v = data[f.name]
            if f.name == "encoder":
                v = build(EncoderConfig, v)
            elif f.name == "decoder":
                v = build(DecoderConfig, v)
            elif isinstance(v, list):
                v = tuple(v)
            kwargs[f.name] = v
        return cls(**kwargs)
    return build(ModelConfig, d)
