//! The RGB → HSV conversion against OpenCV's on 3000 random colours and edge cases
//! (fixture from `tools/reference/make_hsv_fixture.py`).

use garmentflow_segmenter::rgb_to_hsv;

#[test]
fn equals_opencv() {
    let text = std::fs::read_to_string(format!(
        "{}/tests/fixtures/hsv_opencv.txt",
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())
    ))
    .unwrap();
    let mut checked = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let v: Vec<u8> = line.split_whitespace().map(|x| x.parse().unwrap()).collect();
        assert_eq!(rgb_to_hsv(v[0], v[1], v[2]), [v[3], v[4], v[5]], "rgb {:?}", &v[..3]);
        checked += 1;
    }
    assert!(checked > 3000);
}
