matcher: xfeat-lighterglue
max_registrations: 36
