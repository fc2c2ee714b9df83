# Poly Haven outdoor HDRIs, 1k (1024 x 512) Radiance .hdr, CC0 (public domain).
# Fetch with: lvs6d hdri fetch hdri_manifests/polyhaven_outdoor_1k.yaml --out hdris/outdoor
# Checksums are not published with the files: the first fetch records them in the output
# folder's hdri.lock.json and later fetches verify against it. For 2k / 4k, replace 1k in
# the URLs and the resolution ([2048, 1024], [4096, 2048]).
name: polyhaven_outdoor_1k
licence: CC0-1.0
source: https://polyhaven.com/hdris/outdoor
items:
  - name: courtyard
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/courtyard_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: dikhololo_night
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/dikhololo_night_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: forest_slope
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/forest_slope_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: kiara_1_dawn
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/kiara_1_dawn_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: kloofendal_48d_partly_cloudy_puresky
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/kloofendal_48d_partly_cloudy_puresky_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: kloppenheim_06
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/kloppenheim_06_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: moonless_golf
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/moonless_golf_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: ninomaru_teien
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/ninomaru_teien_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: portland_landing_pad
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/portland_landing_pad_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: potsdamer_platz
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/potsdamer_platz_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: rainforest_trail
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/rainforest_trail_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: rooitou_park
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/rooitou_park_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: shanghai_bund
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/shanghai_bund_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: spruit_sunrise
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/spruit_sunrise_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: ulmer_muenster
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/ulmer_muenster_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: venice_sunset
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/venice_sunset_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: wide_street_01
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/wide_street_01_1k.hdr
    resolution: [1024, 512]
    sha256: null
  - name: wide_street_02
    url: https://dl.polyhaven.org/file/ph-assets/HDRIs/hdr/1k/wide_street_02_1k.hdr
    resolution: [1024, 512]
    sha256: null
