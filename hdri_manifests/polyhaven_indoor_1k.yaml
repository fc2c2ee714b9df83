# Poly Haven indoor HDRIs, 1k (1024 x 512) Radiance .hdr, CC0 (public domain).
# Fetch with: lvs6d hdri fetch hdri_manifests/polyhaven_indoor_1k.yaml --out hdris/indoor
# Checksums are not published with the files: the first fetch records them in the output
# folder's hdri.lock.json and later fetches verify against it. For 2k / 4k, replace 1k in
# the URLs and the resolution ([2048, 1024], [4096, 2048]).
name: polyhaven_indoor_1k
licence: CC0-1.0
source: https://polyhaven.com/hdris/indoor
items:
  - name: aerodynamics_workshop
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/aerodynamics_workshop_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: autoshop_01
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/autoshop_01_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: brown_photostudio_02
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/brown_photostudio_02_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: empty_warehouse_01
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/empty_warehouse_01_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: hotel_room
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/hotel_room_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: lebombo
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/lebombo_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: photo_studio_loft_hall
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/photo_studio_loft_hall_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: st_fagans_interior
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/st_fagans_interior_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: studio_small_01
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_01_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: studio_small_03
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_03_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: studio_small_08
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_08_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: studio_small_09
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/studio_small_09_1k.hdr
    resolution: [1024, 512]
    sha256: null
