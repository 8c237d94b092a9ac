matcher: xfeat-lighterglue
