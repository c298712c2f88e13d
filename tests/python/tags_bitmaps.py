"""Peer for skytrack-tags: checks our family bitmaps against OpenCV's aruco AprilTag dictionaries.

Usage: tags_bitmaps.py FAMILY FILE. FILE holds, per id, one line "id c0 c1 ... cN" with the
total_width x total_width cells of our bitmap row-major. OpenCV draws only the black border square
and payload, and its AprilTag dictionaries store each code rotated by 180 degrees relative to the
C library's `apriltag_to_image`, so we compare the inner square rotated by 180 degrees.
Prints "ok N" or exits non-zero naming the first mismatching id.
"""
import sys

import cv2
import numpy as np

DICTS = {
    "tag16h5": cv2.aruco.DICT_APRILTAG_16h5,
    "tag25h9": cv2.aruco.DICT_APRILTAG_25h9,
    "tag36h11": cv2.aruco.DICT_APRILTAG_36h11,
}


def main():
    family, path = sys.argv[1], sys.argv[2]
    dictionary = cv2.aruco.getPredefinedDictionary(DICTS[family])
    n = 0
    with open(path) as f:
        for line in f:
            vals = [int(v) for v in line.split()]
            tag_id, cells = vals[0], np.array(vals[1:], dtype=np.uint8)
            width = int(round(len(cells) ** 0.5))
            ours = cells.reshape(width, width)[1:-1, 1:-1]
            theirs = cv2.aruco.generateImageMarker(dictionary, tag_id, width - 2)
            if not (np.rot90(ours, 2) == theirs).all():
                print(f"{family} id {tag_id}: ours\n{ours}\nOpenCV\n{theirs}", file=sys.stderr)
                sys.exit(1)
            n += 1
    if n != dictionary.bytesList.shape[0]:
        print(f"{family}: compared {n} ids, OpenCV has {dictionary.bytesList.shape[0]}", file=sys.stderr)
        sys.exit(1)
    print(f"ok {n}")


if __name__ == "__main__":
    main()
