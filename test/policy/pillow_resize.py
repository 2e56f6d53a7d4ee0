#!/usr/bin/python3
"""Reference resize for test/unit/policy_preprocess_test.cpp: the reference policies' image pipeline in Pillow.

    pillow_resize.py IN OUT W H [--crop] [--box X0 Y0 X1 Y1]
    pillow_resize.py --batch LIST     (one "IN OUT W H [--crop] [--box X0 Y0 X1 Y1]" per line)
    pillow_resize.py --version

Reads IN (any format Pillow reads, converted to RGB), optionally applies the reference's 4:3 centre crop
(visualnav-transformer data_utils / deployment utils transform_images: torchvision center_crop semantics, written
here with Pillow only so that the test needs nothing but python3-pil), then `Image.resize((W, H), Image.BICUBIC)`
(optionally with Pillow's `box`), and writes OUT (format by extension; the test uses binary PPM).
Exit status 0 on success, 2 on bad usage, 3 when Pillow is missing.
"""
import sys

IMAGE_ASPECT_RATIO = 4 / 3  # as in vint_train/data/data_utils.py


def python_round(v):
    return int(round(v))  # round half to even, like the reference


def center_crop(img, crop_h, crop_w, Image):
    """torchvision.transforms.functional.center_crop (0.14) for a PIL image: zero padding, then crop."""
    w, h = img.size
    if crop_w > w or crop_h > h:
        left = (crop_w - w) // 2 if crop_w > w else 0
        top = (crop_h - h) // 2 if crop_h > h else 0
        right = (crop_w - w + 1) // 2 if crop_w > w else 0
        bottom = (crop_h - h + 1) // 2 if crop_h > h else 0
        padded = Image.new(img.mode, (w + left + right, h + top + bottom), 0)
        padded.paste(img, (left, top))
        img = padded
        w, h = img.size
        if crop_w == w and crop_h == h:
            return img
    top = python_round((h - crop_h) / 2.0)
    left = python_round((w - crop_w) / 2.0)
    return img.crop((left, top, left + crop_w, top + crop_h))


def aspect_crop(img, Image):
    w, h = img.size
    if w > h:
        return center_crop(img, h, int(h * IMAGE_ASPECT_RATIO), Image)
    return center_crop(img, int(w / IMAGE_ASPECT_RATIO), w, Image)


def main(argv):
    try:
        from PIL import Image
        import PIL
    except ImportError as e:
        print(f"pillow_resize.py: Pillow is not available ({e}); install python3-pil", file=sys.stderr)
        return 3
    if argv[1:] == ["--version"]:
        print(PIL.__version__)
        return 0
    if len(argv) == 3 and argv[1] == "--batch":
        with open(argv[2]) as f:
            jobs = [line.split() for line in f if line.strip()]
    else:
        jobs = [argv[1:]]
    for job in jobs:
        rc = run_job(job, Image)
        if rc != 0:
            return rc
    return 0


def run_job(args, Image):
    crop = "--crop" in args
    args = [a for a in args if a != "--crop"]
    box = None
    if "--box" in args:
        i = args.index("--box")
        box = tuple(float(v) for v in args[i + 1:i + 5])
        del args[i:i + 5]
    if len(args) != 4 or (box is not None and len(box) != 4):
        print(__doc__, file=sys.stderr)
        return 2
    src, dst, width, height = args[0], args[1], int(args[2]), int(args[3])
    img = Image.open(src).convert("RGB")
    if crop:
        img = aspect_crop(img, Image)
    resample = Image.Resampling.BICUBIC if hasattr(Image, "Resampling") else Image.BICUBIC
    out = img.resize((width, height), resample, box=box)
    out.save(dst)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
